"""Measured magnitudes of the MDP rewards' mean and variance terms, per estimator and variance scale.

``python -m baselines.reward_terms`` flies one lawnmower team (the same tracks, so the same soundings,
for every estimator) on a scenario, stops at a few mission times, and prints for vehicle 0's own
belief, over the navigable cells:

* ``v0``: the estimator's unmeasured-cell variance; ``scale``: the variance scale (``auto`` =
  :func:`agents.rewards.balanced_var_scale`, or the implementation's 10000);
* ``sd(mu)``: the spread (standard deviation over cells) of the UCB mean term ``mu``;
* ``sd(b*s*var)``: the spread of the UCB variance term ``beta_t * scale * var`` (``beta_t`` at the
  vehicle's planning round = its decisions so far);
* ``ratio``: ``sd(b*s*var) / sd(mu)``, how much the variance term weighs against the mean term in
  the choice between cells (the balance the scale sets);
* ``s*var (unmeasured / median)``: ``scale * var`` of an unmeasured cell and the median over cells,
  the quantity MVI divides by (its implementation form).

The paper's balance is Fast GPR (``combine="mean"``) at 10000; ``exact_gp`` at ``auto`` (400) should
give about the same ratio, and at 10000 about 25 times more (``docs/faithful.md``).

Arguments: ``--scenario`` (paper-1), ``--vehicles`` (3), ``--times`` (600 1500 3000),
``--estimators`` (exact_gp fast_gpr), ``--seed`` (0).
"""

from __future__ import annotations

import argparse

import numpy as np


def measure(scenario: str, vehicles: int, times, estimator: str, seed: int = 0):
    """Rows ``(estimator, t, v0, scale_name, scale, sd_mu, sd_var_term, ratio, s*v0, median s*var)``."""
    import channel_env
    from agents import POLICIES, make_team
    from agents.rewards import PAPER_VAR_SCALE, balanced_var_scale, ucb_beta

    env = channel_env.parallel_env(scenario=scenario, n_vehicles=vehicles, estimator=estimator,
                                   max_time_s=float(max(times)) + 1.0)
    obs, infos = env.reset(seed=seed)
    u = env.unwrapped
    team = make_team(env, POLICIES["lawnmower"], np.random.SeedSequence([seed, 0x5EED]))
    out, pending, decisions = [], sorted(float(t) for t in times), 0
    agent = u.possible_agents[0]
    while env.agents and pending:
        if infos[agent]["needs_action"]:
            decisions += 1
        obs, _, _, _, infos = env.step(team.actions(obs, infos, u.mission_time_s))
        while pending and u.mission_time_s >= pending[0]:
            t = pending.pop(0)
            view = u.onboard(agent)
            nav = np.asarray(view.geometry.navigable, bool)
            mu = np.asarray(view.mean, float)[nav]
            var = np.asarray(view.var, float)[nav]
            v0 = float(view.unmeasured_var)
            beta = ucb_beta(int(nav.sum()), max(decisions, 1))
            for name, s in (("auto", balanced_var_scale(v0)), ("10000", PAPER_VAR_SCALE)):
                term = beta * s * var
                sd_mu = float(np.std(mu))
                out.append((estimator, t, v0, name, s, sd_mu, float(np.std(term)),
                            float(np.std(term)) / sd_mu if sd_mu > 0 else float("nan"), s * v0,
                            float(np.median(s * var))))
    env.close()
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m baselines.reward_terms", description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper-1")
    p.add_argument("--vehicles", type=int, default=3)
    p.add_argument("--times", type=float, nargs="+", default=[600.0, 1500.0, 3000.0])
    p.add_argument("--estimators", nargs="+", default=["exact_gp", "fast_gpr"])
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    print(f"UCB / MVI reward terms on {a.scenario}, {a.vehicles} lawnmower vehicles, seed {a.seed}, "
          "vehicle 0's own belief, navigable cells")
    print(f"{'estimator':<10}{'t (s)':>7}{'v0':>8}{'scale':>7}{'(value)':>9}{'sd(mu)':>9}{'sd(b*s*var)':>13}"
          f"{'ratio':>8}{'s*v0':>8}{'med s*var':>11}")
    for est in a.estimators:
        for row in measure(a.scenario, a.vehicles, a.times, est, a.seed):
            e, t, v0, name, s, sd_mu, sd_v, ratio, sv0, med = row
            print(f"{e:<10}{t:>7.0f}{v0:>8.3g}{name:>7}{s:>9.4g}{sd_mu:>9.2f}{sd_v:>13.1f}{ratio:>8.2f}"
                  f"{sv0:>8.4g}{med:>11.3g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
