"""``python -m stratoship.engine.precompile LAW CORE L [--full] [--plugin FILE]``: compile one
variant.

Run by :func:`stratoship.engine.codegen.compile_elsewhere` in a second process: it runs a
one-step batch of the registered law ``LAW`` (its defaults; the compiled code depends on
the law's class and the lane count only) through the core function ``CORE``
(``run_groups_serial``) with ``L`` lanes, which compiles both into the kernel cache, and
exits; ``CORE`` ``none`` compiles the law's functions only (and, before them, the
functions the core calls out of line, :func:`stratoship.engine.kernel.compile_callees`;
after them the CSV writer's kernel, :func:`stratoship.float_text.compile_now`). The batch
is the paper's scenario, which runs in the lean core; ``--full`` gives it a light constant
wind, which runs in the full core (the same types, so the same code).
"""

from __future__ import annotations

import argparse


def main(argv: list[str] | None = None) -> int:
    """Compile the variant; exit status 0 once it is in the cache."""
    parser = argparse.ArgumentParser(prog="python -m stratoship.engine.precompile")
    parser.add_argument("law")
    parser.add_argument("core", choices=["run_groups_serial", "none"])
    parser.add_argument("lanes", type=int)
    parser.add_argument("--full", action="store_true", help="the full core, not the lean one")
    parser.add_argument("--plugin", action="append", default=[])
    args = parser.parse_args(argv)

    from stratoship.control.registry import law_class, load_plugin
    from stratoship.engine.batch import LANES, start_batch
    from stratoship.engine.codegen import law_functions
    from stratoship.engine.kernel import compile_callees
    from stratoship.scenario import scenario_preset

    for path in args.plugin:
        load_plugin(path)
    try:
        law = law_class(args.law)()
    except KeyError as exc:
        raise SystemExit(f"precompile: {exc.args[0]}") from None
    sc = scenario_preset("yang2019")
    if args.lanes not in (1, LANES):
        raise SystemExit(f"lanes must be 1 or {LANES}, got {args.lanes}")
    if args.core == "none":  # the law's functions only
        compile_callees()  # first: the core's compile meets these some seconds in
        law_functions(law, args.lanes)
        # and, on this core that is idle once the law is compiled, the CSV writer's kernel,
        # which the first run's trajectory needs (front end: imported here, not above)
        from stratoship.float_text import compile_now

        compile_now()
        return 0
    runs = args.lanes
    start_batch(
        plant=[sc.params] * runs, nominal=sc.params, controller=law, aero=sc.aero,
        disturbance=sc.disturbance, eta0=sc.eta0, nu0=sc.nu0, eta_d=sc.eta_d, rho=sc.rho,
        duration=sc.dt, dt=sc.dt, parallel=False, wind=(1.0, 0.0) if args.full else (0.0, 0.0),
    ).advance()  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
