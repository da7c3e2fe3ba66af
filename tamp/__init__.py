"""ario-tamp planner core: world model, visibility, hidden-target poses and the search planners.

Pure and deterministic: its only I/O is loading scene and robot files.
"""
