"""01: simulate one controller on a paper scenario and print its indices.

Run: ``.venv/bin/python examples/01_simulate_scenario.py``
"""

from exort.research.metrics import tracking_indices
from exort.research.scenario import load_scenario
from exort.research.simulate import simulate

scenario = load_scenario("paper_s1").replace(duration=3.0)  # the first 3 s of scenario 1
result = simulate(scenario, "computed_torque")
indices = tracking_indices(result.t, result.q, result.q_d, result.tau)
print(f"{result.controller} on {scenario.name} ({scenario.duration:g} s, {result.wall_s:.2f} s wall)")
for name, value in indices.items():
    print(f"  {name:<9} {value:.4g}")
