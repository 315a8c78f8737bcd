"""The command line: one argparse tree (:mod:`.main`), one module per command group."""
