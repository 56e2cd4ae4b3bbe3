site_name: mocosim
site_description: Robot motion-control laws as FMI co-simulation units, recorded to MCAP, validated from the logs, viewed in rerun.
docs_dir: docs
site_dir: site
theme:
  name: material
  features: [navigation.sections, content.code.copy]
markdown_extensions: [tables, admonition, toc]
nav:
  - Home: index.md
  - Scenarios: scenarios.md
  - Scenario keys: scenario-keys.md
  - The log: log.md
  - Laws: laws.md
  - Laws and blocks (reference): blocks.md
  - Checks and the gate: checks.md
  - Claims: claims.md
  - Batch runs: batch.md
  - Reliability and security: reliability.md
  - Interoperability: interop.md
  - Benchmarks: benchmarks.md
  - Mutation testing: mutation.md
  - Layout and design notes: design.md
