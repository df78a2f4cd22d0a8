"""Check a mechanism file before running it (the tutorial "Bring your own mechanism")."""
from closedchain.analysis.config import load_scenario
from closedchain.analysis.scenario import check_scenario

scenario = load_scenario("docs/tutorials/two_arm_bar.toml")   # schema, units, mechanism
mechanism = scenario.mechanism
print("joints:", ", ".join(mechanism.joint_names))
print(f"n_q = {mechanism.joint_count}, n_c = {mechanism.constraint_count}, "
      f"mobility = {mechanism.mobility}, internal coordinates = {mechanism.internal_count}")
controller = scenario.controller()                  # derives the linearization
channels = [c.name for c in controller.system.channels]
print("outputs (relative degree):", ", ".join(
    f"{name} ({degree})" for name, degree in zip(channels,
                                                 controller.linearization.relative_degrees)))
check_scenario(scenario)       # every sample of the path: reach, joint limits, cond(Phi)
print("check_scenario: every sample of the desired path is reachable and regular")
