"""predgait.osim"""
