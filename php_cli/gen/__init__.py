"""Raw dataset generation (``php gen-data``): config, work plan, episodes, the run.

``config`` owns ``GenConfig``; ``episode`` the work plan and one episode's simulation,
sensors and table; ``schema`` the raw frame columns; ``run`` a whole (resumable,
parallel, split) generation into a ``DatasetWriter``.
"""
