"""Designs as resources: the registry of every design the server knows (the default one is its
entry that always exists), the builds that run in child processes, and the store on disk.

Nothing is imported here: a build's child process imports `build_process` before anything heavy
(it lowers its CPU priority first), so the package itself must stay empty.
"""
