# Nightly regression: the nightly suite against results/baselines/nightly/summary.json (or the suite
# named in a manual run), with its summary, report and comparison kept as artifacts.
name: nightly
on:
  schedule:
    - cron: "30 2 * * *"   # 02:30 UTC every day
  workflow_dispatch:
    inputs:
      suite:
        description: suite to run (tiny | smoke | nightly | full)
        default: nightly
jobs:
  nightly:
    runs-on: ubuntu-latest
    timeout-minutes: 120
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: install (Mesa EGL for offscreen rendering, the project and its extras)
        run: make install
      - name: run the suite and compare with the baseline
        run: scripts/nightly.sh --suite "${{ github.event.inputs.suite || 'nightly' }}" --keep 1 --out results/nightly
      - name: keep summary, report and comparison
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: nightly-${{ github.run_id }}
          path: |
            results/nightly/latest/summary.json
            results/nightly/latest/summary.csv
            results/nightly/latest/report.md
            results/nightly/latest/plots/
            results/nightly.compare.txt
          if-no-files-found: warn
