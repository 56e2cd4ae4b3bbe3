# Example: the tests and the validation gate on every push, with the JUnit report and the
# rerun recordings as artifacts (open an .rrd with `rerun file.rrd`).
name: validate
on: [push, pull_request]
jobs:
  gate:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with: {python-version: "3.11"}
      - run: make test
      - run: .venv/bin/mocosim gate scenarios/suite.yaml -o logs/gate -j 2 --junit logs/gate/junit.xml --markdown "$GITHUB_STEP_SUMMARY" --rrd logs/gate/rrd
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: validation
          path: |
            logs/gate/junit.xml
            logs/gate/rrd/*.rrd
