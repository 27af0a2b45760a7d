"""glimpse on a Dask cluster: plans of references, render runs and sweeps as tasks that run the
`glimpse` binary on workers, gathered into one directory as `glimpse report` reads it."""

from .driver import DaskBackend, SerialBackend, Summary, execute
from .plan import Plan, PlanError, Task, load, parse, select

__all__ = ["DaskBackend", "SerialBackend", "Summary", "execute", "Plan", "PlanError", "Task",
           "load", "parse", "select"]
