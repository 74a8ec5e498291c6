"""predgait.bridge"""
