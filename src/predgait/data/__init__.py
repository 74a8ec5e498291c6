"""predgait.data"""
