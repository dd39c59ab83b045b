"""Suites: many episodes (scene families x seeds x SLAM systems x navigation modes), each run in its own
process by a local pool or Ray, summarized with bootstrap confidence intervals, reported, and compared
with a baseline.

    matrix.py     suite files (YAML) -> validated SuiteSpec -> EpisodeSpecs; suites/*.yaml the shipped ones
    executors.py  one fresh process per episode: local pool or Ray
    worker.py     the episode process (`python -m harness.suite.worker EPISODE_DIR`)
    runner.py     the story of `hsb suite`: plan, run (resumable), summarize, report
    stats.py      seeded bootstrap intervals (pure)
    summary.py    episode folders -> summary.json / summary.csv
    report.py     report.md and its plots
    compare.py    `hsb compare`: paired differences against a baseline, tolerances, exit code
"""
