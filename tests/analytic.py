"""Stand-ins for the FMU in the fast tier: executors whose indices are closed-form functions."""

from halftruck.execution.executors import serial_tasks


class AnalyticExecutor:
    """Stands in for the FMU: indices as closed-form functions of the suspension parameters.

    It implements the whole :class:`~halftruck.execution.executors.Executor` protocol: jobs run
    here one after another, and it declares that it simulates no time series
    (``runs_traces = False``), so traced analyses (Annex II) are left out."""

    workers = 1
    in_process = True
    runs_traces = False

    def __init__(self, fn, model_id="analytic", on_call=None):
        self.fn = fn
        self.calls = 0
        self.batches = 0
        self.model_id = model_id
        self.on_call = on_call
        self.sim_seconds = 0.0

    def map_runs(self, runs, stop_time):
        self.calls += len(runs)
        self.batches += 1
        if self.on_call:
            self.on_call(self)
        return [self.fn(p) for p in runs]

    def map_traces(self, jobs, interval, outputs):
        return [(None, "an analytic stand-in simulates no time series")] * len(jobs)

    def map_tasks(self, fn, items, on_done=None, log=None, folder=None):
        return serial_tasks(self, fn, items, on_done, log)

    def close(self):
        pass
