"""The one exception type of the mocap readers (BVH, ASF/AMC, retargeting).

Every problem with an input file is raised as `MocapError`, whose message starts with the file's name as
the caller gave it, then the problem: ``dataset-2_x.bvh: frame 12 has 131 values, expected 132``. It is a
`ValueError`, so callers that already catch bad input keep working.
"""

from __future__ import annotations


class MocapError(ValueError):
    """A mocap file that cannot be read.

    `MocapError(name, problem)` gives the message "name: problem"; `MocapError(message)` (one argument)
    takes an already formatted "name: problem" message as it is.
    """

    def __init__(self, name: str, problem: str | None = None) -> None:
        if problem is None:
            name, sep, problem = name.partition(": ")
            if not sep:
                name, problem = "", name
        self.name = name
        self.problem = problem
        super().__init__(f"{name}: {problem}" if name else problem)

    def __reduce__(self) -> tuple[type[MocapError], tuple[str, str]]:  # picklable across processes
        return (type(self), (self.name, self.problem))
