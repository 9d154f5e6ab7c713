"""A test probe, imported at start-up by every Python process that has this folder on PYTHONPATH: with
``SKELWAM_RANK_PROBE=<folder>`` set, each rank of an accelerate run writes, as it ends training, the
sha256 of every parameter of its (unwrapped) model to ``<folder>/rank<i>.json``, and leaves the process
group to be destroyed at exit, after the DDP model (see ``_record_then_end``)."""

import os

if os.environ.get("SKELWAM_RANK_PROBE"):
    import atexit
    import hashlib
    import json
    from pathlib import Path

    import accelerate

    _end_training = accelerate.Accelerator.end_training

    def _record_then_end(self):
        folder = Path(os.environ["SKELWAM_RANK_PROBE"])
        folder.mkdir(parents=True, exist_ok=True)
        model = self.unwrap_model(self._models[0])
        params = {n: hashlib.sha256(p.detach().cpu().contiguous().numpy().tobytes()).hexdigest() for n, p in model.named_parameters()}
        (folder / f"rank{self.process_index}.json").write_text(json.dumps({"ranks": self.num_processes, "params": params}))
        # lerobot-train ends training (destroying the gloo process group) while its DDP model still lives; the model's
        # reducer then frees the destroyed group as train() returns, which deadlocked a rank once in seven CI runs
        # (~ProcessGroupGloo waiting on a mutex). The group goes at exit instead, after the model.
        atexit.register(_end_training, self)

    accelerate.Accelerator.end_training = _record_then_end
