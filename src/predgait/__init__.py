"""predgait: physics-based predictive simulation of human gait.

Layers (each imports only the ones listed before it):
``errors/paths`` → ``osim`` → ``bridge`` → ``physics`` → ``data`` → ``problem`` → ``solve``
→ ``analysis`` → ``study`` → ``cli``.
"""

__version__ = "0.1.0"
