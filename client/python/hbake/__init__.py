"""Python client for the hbake bake daemon (docs/api.md), standard library only.

    import hbake
    client = hbake.Client("http://127.0.0.1:8080", token=None)
    job = client.submit("rocks.png", {"outputs": ["shadowed_normal"], "depth": 0.08})
    job.wait(on_progress=lambda j: print(j.stage, j.fraction))
    paths = job.download("out/")
"""
from .client import BatchItem, Client, Job, batch_key, normalised_spec
from .errors import HbakeError, JobNotSucceeded, ServerUnreachable
from .types import Device, Plan, PlanEffect, PlanStage

__all__ = [
    "BatchItem",
    "Client",
    "Device",
    "HbakeError",
    "Job",
    "JobNotSucceeded",
    "Plan",
    "PlanEffect",
    "PlanStage",
    "ServerUnreachable",
    "batch_key",
    "normalised_spec",
]
__version__ = "0.1.0"
