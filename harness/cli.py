"""The `hsb` command line. `hsb eval` is dispatched before anything heavy is imported, so scoring a pair
of trajectory files starts in a fraction of evo's time; every other command uses typer."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Optional

DEFAULT_RUNS_DIR = Path("results/runs")


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit code 2."""


def main(argv: list[str] | None = None) -> int:
    # One BLAS thread: an episode is single-threaded by design (suites run one per core), and idle BLAS
    # workers spinning would be billed to compute.* figures. Must be set before numpy loads.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "eval":
        from harness.eval_cli import main as eval_main

        return eval_main(argv[1:])
    app = _build_app()
    try:
        rc = app(args=argv, prog_name="hsb", standalone_mode=False)  # the command's return value
    except UsageError as exc:
        print(f"hsb: error: {exc}", file=sys.stderr)
        return 2
    except _click_exceptions() as exc:  # typer's own usage errors (unknown option, bad type)
        exc.show()
        return 2
    except KeyboardInterrupt:
        print("hsb: interrupted", file=sys.stderr)
        return 130
    except SystemExit as exc:
        return int(exc.code or 0)
    return rc if isinstance(rc, int) else 0


def _click_exceptions():
    import click

    return (click.UsageError, click.BadParameter, click.exceptions.NoSuchOption)


def _validate_names(spec) -> None:
    """Unknown names get one line that lists the valid ones, before any folder is made."""
    import nav.registry
    import robots
    import scenes
    import slam.registry
    from robots.walker import Walker

    checks = (
        ("scene", spec.scene, scenes.names()),
        ("robot", spec.robot, robots.names()),
        ("SLAM system", spec.slam, slam.registry.names()),
        ("gait", spec.gait, list(Walker.gaits)),
        ("navigator", spec.nav, nav.registry.names()),
    )
    for what, value, valid in checks:
        if value not in valid:
            raise UsageError(f"unknown {what} {value!r}; valid: {', '.join(valid)}")
    _refuse_unbuilt_settings(spec)
    try:  # the systems' own signatures judge their options, before anything runs
        slam.registry.check_options(spec.slam, spec.slam_constructor_options())
        nav.registry.check_options(spec.nav, spec.nav_options)
    except ValueError as exc:
        raise UsageError(f"invalid slam_options / nav_options: {exc}") from None


def _refuse_unbuilt_settings(spec, flags_given: frozenset[str] = frozenset()) -> None:
    """Settings whose feature is not built yet would be silently ignored: refuse them instead, whether
    they came as a flag or from a --config file (a spec.yaml with the defaults re-runs fine)."""
    from harness.spec import EpisodeSpec

    default = EpisodeSpec()
    import slam.registry

    if ("--no-loop-closure" in flags_given or not spec.loop_closure) and not slam.registry.has_loop_closure(spec.slam):
        raise UsageError(f"--no-loop-closure is not supported: SLAM system {spec.slam!r} has no loop closure to turn off")
    from harness.tasks import task_name_for

    tour = task_name_for(spec.nav) == "tour"
    unbuilt = (
        ("--goals", "goals", tour, "goals are for point-goal navigators (--nav other than tour)"),
        ("--planner", "planner", "planner" not in _constructor_params(spec.nav), "planners are for --nav ompl"),
    )
    for flag, field, refused, why in unbuilt:
        if refused and (flag in flags_given or getattr(spec, field) != getattr(default, field)):
            raise UsageError(f"{flag} is not supported: {why}")


def _constructor_params(nav_name: str) -> set[str]:
    import nav.registry
    from harness.options import constructor_params

    return constructor_params(nav.registry.factory(nav_name))


def _spec_from_options(config: Optional[Path], overrides: dict):
    from pydantic import ValidationError

    from harness.spec import EpisodeSpec

    try:
        base = EpisodeSpec.from_yaml_file(config).model_dump() if config else {}
        base.update({k: v for k, v in overrides.items() if v is not None})
        return EpisodeSpec.model_validate(base)
    except FileNotFoundError:
        raise UsageError(f"config file not found: {config}") from None
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err["loc"]) or "spec"
        raise UsageError(f"invalid {where}: {err['msg']}") from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _print_metrics_table(metrics: dict, episode_dir: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    from harness.results import labels, table_rows

    slam_label, nav_label = labels(metrics)
    table = Table(title=f"{metrics.get('episode', {}).get('id')}: status {metrics['status']}",
                  caption=f"slam={slam_label}  nav={nav_label}", min_width=64)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for name, value in table_rows(metrics):
        table.add_row(name, "-" if value is None else (f"{value:.4g}" if isinstance(value, float) else str(value)))
    console = Console()
    console.print(table)
    console.print(f"episode folder: {episode_dir}")


def _build_app():
    import typer

    app = typer.Typer(add_completion=False, no_args_is_help=False,
                      help="humanoid-slam-bench: visual SLAM and navigation on a walking humanoid.")

    for add in (_add_run_command, _add_replay_command, _add_tool_commands, _add_suite_commands,
                _add_compare_command):
        add(app, typer)
    return app


# Each _add_* registers commands on the app: typer needs them as functions defined where `typer` is
# imported (lazily, so that `hsb eval` starts fast).
def _add_run_command(app, typer) -> None:
    @app.command()
    def run(
        scene: Optional[str] = typer.Option(None, help="scene family (hsb list scenes)"),
        seed: Optional[int] = typer.Option(None, help="episode seed: scene, walk, noise"),
        robot: Optional[str] = typer.Option(None, help="robot model (hsb list robots)"),
        slam: Optional[str] = typer.Option(None, help="SLAM system (hsb list slam)"),
        no_loop_closure: bool = typer.Option(False, "--no-loop-closure"),
        nav: Optional[str] = typer.Option(None, help="navigator (hsb list nav): tour (oracle route follower) "
                                          "runs the tour task, any other the pointnav task"),
        tour_length: Optional[float] = typer.Option(None, help="tour length, m (default 60)"),
        goals: Optional[int] = typer.Option(None, help="pointnav: number of goals K (default 3)"),
        success_radius: Optional[float] = typer.Option(None, help="pointnav: success radius, m (default 0.36, Habitat PointNav challenge)"),
        planner: Optional[str] = typer.Option(None, help="--nav ompl: rrtconnect (default), rrtstar, informedrrtstar, bitstar, prmstar (PRM* grows on wall-clock time: not bit-reproducible)"),
        dynamic: Optional[int] = typer.Option(None, help="people-like moving obstacles"),
        gait: Optional[str] = typer.Option(None, help="steady | human | aggressive"),
        look_around: Optional[float] = typer.Option(None, help="head sweeps, deg/s (0 = off for every gait, max 90)"),
        texture_density: Optional[float] = typer.Option(None),
        duration: Optional[float] = typer.Option(None, help="cap on sim time, s"),
        record: bool = typer.Option(False, "--record", help="write a sensor log for export and replay"),
        rerun: bool = typer.Option(False, "--rerun", help="write episode.rrd (open it with hsb view)"),
        ideal: bool = typer.Option(False, "--ideal", help="noise-free sensors: perfect calibration, no time "
                                   "offset, no image, depth or IMU noise, no blur"),
        out: Path = typer.Option(DEFAULT_RUNS_DIR, help="runs folder: the episode goes to OUT/<run-id>/<episode-id>"),
        config: Optional[Path] = typer.Option(None, help="episode spec YAML; flags override it"),
    ):
        """Run one episode and print its scores."""
        from harness.episode import Episode, EpisodeError, new_run_dir

        given = {flag for flag, value in (("--no-loop-closure", no_loop_closure or None), ("--goals", goals),
                                          ("--planner", planner)) if value is not None}
        spec = _spec_from_options(config, {
            "scene": scene, "seed": seed, "robot": robot, "slam": slam,
            "loop_closure": False if no_loop_closure else None, "nav": nav, "tour_length_m": tour_length,
            "goals": goals, "success_radius_m": success_radius, "planner": planner, "dynamic": dynamic,
            "gait": gait, "look_around_dps": look_around, "texture_density": texture_density,
            "duration_s": duration, "record": record or None, "rerun": rerun or None,
        })
        if ideal:
            from harness.sim.rig import ideal_rig

            spec = spec.model_copy(update={"rig": ideal_rig(spec.rig)})
        _validate_names(spec)
        _refuse_unbuilt_settings(spec, frozenset(given))
        run_dir = new_run_dir(out)
        episode_dir = run_dir / spec.episode_id
        try:
            metrics = Episode(spec, episode_dir, progress=_progress_printer()).run()
        except EpisodeError as exc:
            first, *more = str(exc).splitlines()  # more: one line per support-scan violation
            print(f"hsb: error: {first} (see {episode_dir / 'events.jsonl'})", file=sys.stderr)
            for line in more:
                print(f"hsb: error: {line}", file=sys.stderr)
            return 1
        _print_metrics_table(metrics, episode_dir)
        return 0 if metrics["status"] == "ok" else 1  # a fall or a timeout fails a nightly job


def _add_tool_commands(app, typer) -> None:
    @app.command()
    def export(
        episode_dir: Path = typer.Argument(..., help="an episode folder that hsb run wrote"),
        format: str = typer.Option(..., "--format", help="tum-rgbd | euroc | rosbag2"),
        out: Path = typer.Option(..., help="output folder"),
    ):
        """Export an episode's sensor data as a TUM RGB-D or EuRoC dataset, or a ROS 2 bag (rosbag2, MCAP)."""
        from harness.export_episode import export_episode

        try:
            export_episode(episode_dir, format, out)
        except (FileNotFoundError, ValueError) as exc:
            raise UsageError(str(exc)) from None
        print(f"exported {episode_dir} as {format} to {out}")

    @app.command()
    def view(
        target: Path = typer.Argument(..., help="an episode folder, a suite run folder or an .rrd file"),
        web: bool = typer.Option(False, "--web", help="serve the web viewer on localhost instead (no display needed)"),
        port: int = typer.Option(9090, help="web viewer port, with --web"),
    ):
        """Open an episode's rerun recording, or a suite's worst episodes, in the rerun viewer."""
        from harness.inspect.viewer import ViewError, view as open_viewer

        try:
            files = open_viewer(target, web=web, port=port)
        except ViewError as exc:
            raise UsageError(str(exc)) from None
        if not web:
            print("opening " + ", ".join(str(f) for f in files))

    def eval_(ctx):
        """Score an estimated trajectory file against ground truth: ATE, RPE, drift (hsb eval --help)."""
        # `hsb eval ...` is dispatched in main() before typer loads; this entry lists it in `hsb --help`
        # and serves callers that go through the app.
        from harness.eval_cli import main as eval_main

        return eval_main(list(ctx.args))

    eval_.__annotations__ = {"ctx": typer.Context}  # a real class: this module's annotations are strings
    app.command("eval", add_help_option=False,
                context_settings={"allow_extra_args": True, "ignore_unknown_options": True})(eval_)

    @app.command("list")
    def list_(what: str = typer.Argument(..., help="scenes | robots | slam | nav | suites")):
        """List the names a flag accepts."""
        import nav.registry
        import robots
        import scenes
        import slam.registry

        from harness.suite.matrix import suite_names

        listings = {"scenes": scenes.names, "robots": robots.names, "slam": slam.registry.names,
                    "nav": nav.registry.names, "suites": suite_names}
        if what not in listings:
            raise UsageError(f"cannot list {what!r}; valid: {', '.join(listings)}")
        for name in listings[what]():
            print(name)


def _add_replay_command(app, typer) -> None:
    @app.command()
    def replay(
        sequence_dir: Path = typer.Argument(..., help="an episode folder that hsb run --record wrote, or a dataset"),
        slam: str = typer.Option(..., help="SLAM system (hsb list slam)"),
        format: str = typer.Option("hsb", "--format", help="hsb | tum-rgbd | euroc"),
        out: Path = typer.Option(DEFAULT_RUNS_DIR, help="runs folder: the replay goes to OUT/<run-id>/<episode-id>-replay-<slam>"),
        no_loop_closure: bool = typer.Option(False, "--no-loop-closure", help="turn the system's loop closure off"),
    ):
        """Feed a recorded sensor log to a SLAM system and print its scores (no simulation, no rendering)."""
        from harness.episode import new_run_dir
        from harness.replay import ReplayError, prepare
        from harness.replay import replay as replay_log

        try:  # everything about the input is checked before a run folder is made
            prepared = prepare(sequence_dir, slam, format, loop_closure=not no_loop_closure)
        except ReplayError as exc:
            raise UsageError(str(exc)) from None
        name = f"{sequence_dir.resolve().name}-replay-{slam}"
        out_dir = new_run_dir(out) / name
        try:
            metrics = replay_log(sequence_dir, slam, out_dir, format, prepared=prepared)
        except Exception as exc:  # the SLAM system crashed: error metrics and traceback are in the folder
            print(f"hsb: error: replay failed: {type(exc).__name__}: {exc} (see {out_dir / 'events.jsonl'})",
                  file=sys.stderr)
            return 1
        metrics.setdefault("episode", {})["id"] = name
        _print_metrics_table(metrics, out_dir)
        return 0



# --- hsb suite / hsb compare (harness/suite/) ---------------------------------------------------------
def _add_suite_commands(app, typer) -> None:
    @app.command()
    def suite(
        name: str = typer.Argument(..., help="a shipped suite (hsb list suites) or a suite YAML file"),
        executor: str = typer.Option("local", help="local (process pool) | ray"),
        address: Optional[str] = typer.Option(None, help="join this Ray cluster instead of starting a local one"),
        workers: int = typer.Option(os.cpu_count() or 1, min=1, help="episodes in flight at once"),
        out: Path = typer.Option(DEFAULT_RUNS_DIR, help="runs folder: the suite goes to OUT/<run-id>/"),
        resume: bool = typer.Option(False, "--resume", help="finish the newest run of this suite in OUT"),
        baseline: Optional[Path] = typer.Option(None, help="summary.json to compare with (exit 1 on regression)"),
        tolerances: Optional[Path] = typer.Option(None, help="tolerances YAML (default results/baselines/tolerances.yaml)"),
        force: bool = typer.Option(False, "--force", help="compare across project/scene/walker/sensor versions"),
    ):
        """Run a suite of episodes (each in its own process) and write summary.json/.csv and report.md.
        Exit 0 once every episode has run (falls and errors are results, listed in the summary); with
        --baseline, the exit code of the comparison."""
        from harness.suite.compare import CompareError, compare, load_summary, load_tolerances, print_comparison
        from harness.suite.matrix import SuiteError, load_suite
        from harness.suite.runner import run_suite

        if executor not in ("local", "ray"):
            raise UsageError(f"unknown executor {executor!r}; valid: local, ray")
        if address and executor != "ray":
            raise UsageError("--address is for --executor ray")
        if executor == "ray":
            import importlib.util

            if importlib.util.find_spec("ray") is None:
                raise UsageError("--executor ray needs Ray: pip install -e '.[ray]'")
        try:  # everything about the input is checked before a folder is made
            spec = load_suite(name)
            for episode in spec.episodes():
                _validate_names(episode)
            base, tols = None, None
            if baseline is not None:
                base, tols = load_summary(baseline), load_tolerances(tolerances)
                if base["suite"] != spec.name:
                    raise UsageError(f"baseline {baseline} is from suite {base['suite']!r}, not {spec.name!r}")
            result = run_suite(spec, out, executor, workers, address, resume)
        except (SuiteError, CompareError) as exc:
            raise UsageError(str(exc)) from None
        c = result.summary["counts"]
        print(f"suite {spec.name}: {result.summary['n_episodes']} episodes (ran {len(result.ran)}, "
              f"{len(result.skipped)} finished before): ok {c['ok']}, fell {c['fell']}, timeout {c['timeout']}, "
              f"error {c['error']}\nsummary: {result.run_dir / 'summary.json'}\nreport:  {result.run_dir / 'report.md'}")
        if base is None:
            return 0
        try:
            comparison = compare(result.summary, base, tols, force)
        except CompareError as exc:
            raise UsageError(str(exc)) from None
        print_comparison(comparison)
        return comparison.exit_code


def _add_compare_command(app, typer) -> None:
    @app.command()
    def compare(
        current: Path = typer.Argument(..., help="summary.json (or its run folder) of the run to judge"),
        baseline: Path = typer.Argument(..., help="summary.json (or its run folder) to judge it against"),
        tolerances: Optional[Path] = typer.Option(None, help="tolerances YAML (default results/baselines/tolerances.yaml)"),
        force: bool = typer.Option(False, "--force", help="compare across project/scene/walker/sensor versions"),
    ):
        """Paired comparison of two suite summaries; exit 1 on a regression, a missing episode or a new error."""
        from harness.suite.compare import CompareError, compare as compare_summaries, load_summary, load_tolerances
        from harness.suite.compare import print_comparison

        try:
            comparison = compare_summaries(load_summary(current), load_summary(baseline),
                                           load_tolerances(tolerances), force)
        except CompareError as exc:
            raise UsageError(str(exc)) from None
        print_comparison(comparison)
        return comparison.exit_code


def _progress_printer():
    """Progress on stderr, a line every 10 sim-seconds (readable in CI logs as on a terminal)."""
    state = {"next": 10.0}

    def show(t: float, cap: float) -> None:
        if t >= state["next"]:
            state["next"] += 10.0
            print(f"  sim {t:6.1f} s", file=sys.stderr, flush=True)

    return show


if __name__ == "__main__":
    sys.exit(main())
