"""
What users run besides the nodes.

``run_scenario`` (:mod:`.scenario`), its results (:mod:`.results`), parameter files
(:mod:`.params_file`), checked command-line numbers (:mod:`.command_line`), node processes
(:mod:`.processes`) and ``benchmark``.
"""
