"""The fleet's robot axis over several local devices: a `jax.sharding.Mesh` with one axis, ``"robots"``.

A `RobotMesh` of D devices places every per-robot array (leading axis R: model
fields that differ between robots, states, trajectories, keys, tasks) with
``NamedSharding(mesh, P("robots"))``, and a batched function runs under
`jax.shard_map`: each device runs the unsharded program on its own R / D
robots (and their samples), so a robot's numbers do not depend on how many
devices share the fleet (on a CPU's forced devices bit for bit:
tests/optim/test_sharding.py). Model fields shared by every robot are replicated.

R not divisible by D is padded to ``D · ceil(R / D)`` robots with *parked*
robots — copies of robot 0 that the caller keeps inactive and whose rows it
drops from every result (`unpad`): they never count. Every device holds
R_pad / D rows; at most D − 1 of all rows are parked.

One device (the default everywhere) means no mesh at all: today's program.
"""

from __future__ import annotations

from dataclasses import dataclass

AXIS = "robots"


def host_device():
    """A context in which the calling thread's JAX work runs on the host's CPU device (jax's default device is per
    thread); a no-op where JAX has no CPU backend (JAX_PLATFORMS without cpu)."""
    import contextlib

    import jax

    try:
        return jax.default_device(jax.devices("cpu")[0])
    except RuntimeError:
        return contextlib.nullcontext()


class DeviceError(ValueError):
    """A device count that this machine or this backend cannot give (one line for the user)."""


def parse_devices(text) -> int | str:
    """``"all"`` or a positive integer (as given on the command line) → ``"all"`` | int."""
    if isinstance(text, int) and not isinstance(text, bool):
        value = text
    elif isinstance(text, str) and text.strip().lower() == "all":
        return "all"
    else:
        try:
            value = int(str(text).strip())
        except ValueError:
            raise DeviceError(f"--devices must be 'all' or a positive integer, got {text!r}") from None
    if value < 1:
        raise DeviceError(f"--devices must be at least 1, got {value}")
    return value


def device_count(devices, backend: str | None = None) -> int:
    """How many local devices ``devices`` ("all" | N) asks for, checked against this machine.

    ``backend``: the resolved rollout backend; ``native`` runs on the host's threads
    and takes one device only (more is a `DeviceError`, not a silent no-op).
    """
    import jax

    want = parse_devices(devices)
    have = jax.local_device_count()
    n = have if want == "all" else want
    if n > 1 and backend == "native":
        raise DeviceError(f"--devices {n} needs backend mjx or mjx-warp (native runs on the host's threads, one device)")
    if n > have:
        kind = jax.local_devices()[0].platform
        raise DeviceError(f"--devices {n}: this machine has {have} {kind} device{'s' if have != 1 else ''}")
    return n


def _pad_rows(a, n: int):
    """``a`` with ``n`` copies of its row 0 appended along axis 0 (numpy stays numpy, JAX stays JAX)."""
    import jax.numpy as jnp
    import numpy as np

    if n == 0:
        return a
    xp = np if isinstance(a, np.ndarray) else jnp
    return xp.concatenate([a, xp.repeat(a[:1], n, axis=0)], axis=0)


@dataclass(frozen=True, eq=False)
class RobotMesh:
    """D local devices in a one-axis mesh ``("robots",)``; see the module docstring."""

    mesh: object

    @staticmethod
    def make(n: int) -> "RobotMesh":
        """A mesh over the first ``n`` local devices of JAX's default backend."""
        import jax
        import numpy as np

        devs = jax.local_devices()
        if not 1 <= n <= len(devs):
            raise DeviceError(f"--devices {n}: this machine has {len(devs)} {devs[0].platform} devices")
        return RobotMesh(jax.sharding.Mesh(np.asarray(devs[:n]), (AXIS,)))

    @property
    def size(self) -> int:
        """D, the number of devices."""
        return self.mesh.devices.size

    @property
    def robots(self):
        """``NamedSharding(mesh, P("robots"))``: the leading axis split over the devices."""
        import jax

        return jax.sharding.NamedSharding(self.mesh, jax.sharding.PartitionSpec(AXIS))

    @property
    def replicated(self):
        import jax

        return jax.sharding.NamedSharding(self.mesh, jax.sharding.PartitionSpec())

    def padded(self, R: int) -> int:
        """R rounded up to a multiple of D: the rows each sharded call holds."""
        return -(-R // self.size) * self.size

    def place(self, tree, R: int):
        """Every leaf of ``tree`` (leading axis R) padded with parked rows (copies of row 0) to `padded` (R) and
        split over the devices; a leaf that already holds `padded` (R) rows is only split."""
        import jax

        Rp = self.padded(R)
        return jax.tree_util.tree_map(lambda a: jax.device_put(_pad_rows(a, Rp - a.shape[0]), self.robots), tree)

    def parked_mask(self, mask, R: int):
        """A (R,) bool mask (e.g. which robots iterate) with the parked rows False, as `padded` (R) rows."""
        import numpy as np

        return np.concatenate([np.asarray(mask, bool), np.zeros(self.padded(R) - R, bool)])

    def place_model(self, mx, axes, R: int):
        """A stacked model (`rtcjax.dynamics.mjx_backend.stack_models`): per-robot leaves (axis 0) padded and split,
        shared leaves (axis None) replicated on every device."""
        import jax

        pad = self.padded(R) - R
        leaves, treedef = jax.tree_util.tree_flatten(mx)
        placed = [jax.device_put(_pad_rows(leaf, pad), self.robots) if ax == 0 else jax.device_put(leaf, self.replicated)
                  for leaf, ax in zip(leaves, treedef.flatten_up_to(axes))]
        return jax.tree_util.tree_unflatten(treedef, placed)

    def model_specs(self, mx, axes):
        """The `PartitionSpec` tree of a stacked model: P("robots") for per-robot leaves, P() for shared ones."""
        import jax

        P = jax.sharding.PartitionSpec
        treedef = jax.tree_util.tree_structure(mx)
        return treedef.unflatten([P(AXIS) if ax == 0 else P() for ax in treedef.flatten_up_to(axes)])

    def shard(self, fn, in_specs, out_specs):
        """``fn`` run per device on its block of robots (`jax.shard_map` over this mesh)."""
        import jax

        return jax.shard_map(fn, mesh=self.mesh, in_specs=in_specs, out_specs=out_specs, check_vma=False)

    @staticmethod
    def unpad(tree, R: int):
        """The first R rows of every leaf: the parked robots' rows dropped."""
        import jax

        return jax.tree_util.tree_map(lambda a: a if a.shape[0] == R else a[:R], tree)


__all__ = ["AXIS", "DeviceError", "RobotMesh", "device_count", "host_device", "parse_devices"]
