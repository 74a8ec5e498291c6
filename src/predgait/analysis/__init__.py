"""predgait.analysis"""
