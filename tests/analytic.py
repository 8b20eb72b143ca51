"""Stand-ins for the FMU in the fast tier: executors whose indices are closed-form functions."""


class AnalyticExecutor:
    """Stands in for the FMU: indices as closed-form functions of the suspension parameters."""

    workers = 1

    def __init__(self, fn, model_id="analytic", on_call=None):
        self.fn = fn
        self.calls = 0
        self.batches = 0
        self.model_id = model_id
        self.on_call = on_call

    def map_runs(self, runs, stop_time):
        self.calls += len(runs)
        self.batches += 1
        if self.on_call:
            self.on_call(self)
        return [self.fn(p) for p in runs]

    def close(self):
        pass
