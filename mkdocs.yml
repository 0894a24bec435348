site_name: hairgen
site_description: Procedural wave-hair assets (Kimoto's displaced hemisphere and half-cylinder) as OBJ, glTF and USD
docs_dir: docs
# the site works from the folder it is built into, served or opened as files
use_directory_urls: false
theme:
  name: material
  # the system's fonts: the site loads nothing from the network (no Google Fonts)
  font: false
  features:
    - navigation.sections
    - navigation.top
    - search.highlight
    - content.code.copy
extra_css:
  - stylesheets/extra.css
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            heading_level: 3
            members_order: source
markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
# --strict turns every warning into a failure: a missing page, image or anchor fails the build
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The method: method.md
  - Configuration:
      - configuration.md
      - Key reference: reference/keys.md
  - Looks and exploring: looks.md
  - Batches and clusters: batches.md
  - Fitting a character: fitting.md
  - Strands: strands.md
  - Hair cards: cards.md
  - Maps and renderers: maps.md
  - What a build writes: outputs.md
  - USD layout: usd.md
  - The pipeline: pipeline.md
  - Performance: performance.md
  - The displacement budget: budget.md
  - Architecture: architecture.md
