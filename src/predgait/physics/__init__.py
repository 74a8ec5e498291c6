"""predgait.physics"""
