"""The one exception type for problems a user can cause and fix."""


class InputError(Exception):
    """Bad user input: the message names the file (or setting), what is wrong, and what to do.

    ``stale`` marks an error that making a file again fixes: the path of that file (a cache the workflow wrote,
    damaged or out of date), which the workflow layer (``talkmesh.stages.rerun_hint``) maps to the rule to rerun.

    Examples
    --------
    >>> raise InputError("meshes/smile.obj", "has 1200 vertices, the neutral has 1210",
    ...                  "export every example mesh from the same base mesh")
    Traceback (most recent call last):
    ...
    talkmesh.core.errors.InputError: meshes/smile.obj: has 1200 vertices, the neutral has 1210; fix: export every ...
    """

    def __init__(self, where, problem, fix=None, stale=None):
        self.where = str(where)
        self.problem = problem
        self.fix = fix
        self.stale = None if stale is None else str(stale)
        message = f"{self.where}: {problem}"
        if fix:
            message += f"; fix: {fix}"
        super().__init__(message)
