"""Training on several processes with PyTorch's own engines: DistributedDataParallel or FSDP.

``torchrun --nproc_per_node N -m star_policy.training.cli ...`` sets RANK / WORLD_SIZE /
LOCAL_RANK; :meth:`Distributed.from_env` then joins the process group (gloo on CPU, NCCL on
CUDA, one GPU per process: ``cuda:LOCAL_RANK``). Without those variables it is one process and
nothing changes.

The data-parallel split keeps the single-process run's arithmetic: the recipe's
``data.batch_size`` is the global batch; rank r trains on samples ``[r b, (r + 1) b)`` of step
s's batch (b = batch / N), its flow noise, times and image augmentation are the global batch's
draws sliced the same way, and the masked flow loss is divided by the global batch's count of
valid steps over N. The gradient the engine averages over ranks is then the gradient of the
global batch's loss, so N processes train the model one process would (to float rounding,
tested with 2 gloo processes).

``run.parallel``: ``ddp`` replicates the model; ``fsdp`` shards it with ``fully_shard`` (FSDP2):
each ViT block, the image and tactile encoders, the future tactile heads, the decoder (one
unit: its layers run through ``project`` / ``finish``, not ``forward``) and the root. Only rank 0
writes checkpoints, metrics, TensorBoard and the loss curve; FSDP checkpoints gather the full
model to rank 0.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch import nn

PARALLEL_MODES = ("ddp", "fsdp")


@dataclass
class Distributed:
    """This process's place in the job (rank 0 of 1 when not launched by torchrun)."""

    rank: int = 0
    world: int = 1
    device: torch.device = torch.device("cpu")

    @classmethod
    def from_env(cls, device: str) -> "Distributed":
        world = int(os.environ.get("WORLD_SIZE", "1"))
        if world <= 1:
            return cls(0, 1, torch.device(device))
        local = int(os.environ.get("LOCAL_RANK", "0"))
        cuda = torch.device(device).type == "cuda"
        if cuda:
            torch.cuda.set_device(local)
        if not dist.is_initialized():
            dist.init_process_group("nccl" if cuda else "gloo")
        return cls(dist.get_rank(), dist.get_world_size(),
                   torch.device("cuda", local) if cuda else torch.device("cpu"))

    @property
    def enabled(self) -> bool:
        return self.world > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    def local_batch(self, batch_size: int) -> int:
        if batch_size % self.world:
            raise ValueError(f"data.batch_size {batch_size} must divide evenly over "
                             f"{self.world} processes")
        return batch_size // self.world

    def shard(self, global_tensor: torch.Tensor) -> torch.Tensor:
        """This rank's rows of a tensor drawn for the global batch."""
        b = global_tensor.shape[0] // self.world
        return global_tensor[self.rank * b:(self.rank + 1) * b]

    def wrap(self, model: nn.Module, mode: str) -> nn.Module:
        """The model under DDP or FSDP (the model itself in one process)."""
        if not self.enabled:
            return model
        if mode == "ddp":
            ids = [self.device.index] if self.device.type == "cuda" else None
            # Some recipes leave parameters out of the loss (w/o SFTP: the VLM's final norm).
            return nn.parallel.DistributedDataParallel(model, device_ids=ids,
                                                       find_unused_parameters=True)
        if mode == "fsdp":
            from torch.distributed.fsdp import fully_shard
            for module in model.modules():
                if type(module).__name__ == "ViTBlock":
                    fully_shard(module)
            for name in ("image_encoder", "tactile_encoder", "future_tactile", "decoder"):
                if getattr(model, name, None) is not None:
                    fully_shard(getattr(model, name))
            return fully_shard(model)
        raise ValueError(f"run.parallel must be one of {PARALLEL_MODES}, got {mode!r}")

    def sum(self, value: float) -> float:
        """The sum of ``value`` over all ranks."""
        if not self.enabled:
            return value
        t = torch.tensor([value], dtype=torch.float64, device=self._comm_device)
        dist.all_reduce(t)
        return float(t[0])

    def mean_metrics(self, record: dict[str, float]) -> dict[str, float]:
        """Each metric averaged over the ranks (every rank must pass the same keys)."""
        if not self.enabled:
            return record
        keys = sorted(record)
        t = torch.tensor([record[k] for k in keys], dtype=torch.float64, device=self._comm_device)
        dist.all_reduce(t)
        return {k: float(v) / self.world for k, v in zip(keys, t)}

    def average_gradients(self, model: nn.Module) -> None:
        """All-reduce every gradient to its mean over ranks (what DDP's backward does)."""
        for p in model.parameters():
            if p.grad is not None:
                dist.all_reduce(p.grad)
                p.grad /= self.world

    def barrier(self) -> None:
        if self.enabled:
            dist.barrier()

    @property
    def _comm_device(self) -> torch.device:
        return self.device if self.device.type == "cuda" else torch.device("cpu")
