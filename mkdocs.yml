site_name: cranectl
site_description: Adaptive anti-swing control of 3D overhead cranes
docs_dir: docs
site_dir: site
strict: true
hooks:
  - tools/mkdocs_hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
nav:
  - Home: index.md
  - Guides:
      - Simulate: guide/simulate.md
      - The chapter job and its report: guide/chapter.md
      - Configs and tuning: guide/tuning.md
      - Your crane: guide/your-crane.md
      - Campaigns: guide/campaigns.md
      - Real time and rigs: guide/realtime.md
      - Compensator structures: guide/structure.md
      - The model and its verification: guide/model.md
      - Realistic conditions: guide/realistic.md
      - python-control and Gymnasium: guide/interop.md
  - API reference:
      - api/index.md
      - cranectl.plant: api/plant.md
      - cranectl.fcmac: api/fcmac.md
      - cranectl.control: api/control.md
      - cranectl.reference and cranectl.metrics: api/reference.md
      - cranectl.sim: api/sim.md
      - cranectl.experiments: api/experiments.md
      - cranectl.report: api/report.md
      - cranectl.tune: api/tune.md
      - cranectl.campaigns: api/campaigns.md
      - cranectl.realtime: api/realtime.md
      - cranectl.interop: api/interop.md
  - Measurements:
      - measurements/index.md
      - Speed: measurements/speed.md
      - Targets: measurements/targets.md
      - Campaigns: measurements/campaign.md
      - Campaigns under noisy-delay: measurements/campaign-realistic.md
      - Compensator structures: measurements/structure.md
      - Real-time loop: measurements/realtime.md
      - Realistic conditions: measurements/realistic.md
      - A learned policy: measurements/learned.md
      - Packaged configs on another crane: measurements/adapted.md
      - Reading the margins: measurements/margins.md
      - Mutation testing: measurements/mutation.md
