"""predgait.study"""
