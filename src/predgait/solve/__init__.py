"""predgait.solve"""
