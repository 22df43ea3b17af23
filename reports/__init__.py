"""isu-bench reports: the identification report (HTML and Markdown) rendered from fit.json and run files.

Reports never refit: they read ``fit.json``, the run files and the paper's tables.
"""
