"""predgait.problem"""
