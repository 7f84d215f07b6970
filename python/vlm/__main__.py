"""``python -m vlm``: the ``vlm`` command (see :mod:`vlm._cli`)."""

from vlm._cli import main

main()
