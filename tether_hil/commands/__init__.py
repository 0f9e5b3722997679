"""The verbs of ``tether-hil``, one module each (as ros2bag's ``verb/``).

Each module has ``HELP`` (one line for ``tether-hil --help``), ``add_arguments(parser)`` and
``main(args) -> int`` over library calls; :mod:`tether_hil.cli` builds the parser from
``VERBS`` and maps the project's errors to exit codes. Heavy imports (matplotlib, the batch
runner, the bag reader) stay inside each ``main``, so ``--help`` stays fast.
"""
VERBS = ('law', 'simulate', 'run', 'bag', 'tune', 'compare', 'roa', 'robustness', 'campaign',
         'optimal', 'view')
