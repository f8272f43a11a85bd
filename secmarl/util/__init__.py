"""What every stage of the pipeline uses: atomic file output and work budgets.

* :mod:`secmarl.util.atomic` -- ``atomic_path``, ``check_output``: every writer writes a
  temporary file and renames it, so no half-written output is ever left;
* :mod:`secmarl.util.budget` -- ``Budget``, ``budget_scope``, ``current``: the context-scoped
  work budget (``--max-states``, ``--timeout``) that the search loops check.
"""
