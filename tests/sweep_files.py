"""Small sweep files shared by the sweep and Dask tests (``tests/`` is on ``sys.path``)."""


def legacy_sweep(iterations: int, grid: str = "step_size = [0.05, 0.1]\n") -> str:
    """A two-seed sweep of the legacy-2026 preset on spring-mass and cart-pole, 2 tasks each.

    ``grid`` is the body of the ``[grid]`` table.
    """
    return f"""
seeds = [0, 1]
[base]
preset = "legacy-2026"
systems = ["spring_mass", "cartpole"]
tasks = 2
iterations = {iterations}
trajectories = 5
horizon = 12
[grid]
{grid}"""
