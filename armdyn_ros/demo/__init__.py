"""armdyn_demo: the guided demo and its plots.

May import every lower part: ``node``, ``sim``, ``ros``, ``wire``, ``core``; not ``cli``.
"""
