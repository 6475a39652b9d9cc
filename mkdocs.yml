site_name: diffterra
site_description: Differentiable terramechanics in JAX — Bekker–Wong wheel–soil model, SPH clay tests and soil-parameter inversion
strict: true
docs_dir: docs
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - admonition
  - toc:
      permalink: true
nav:
  - Home: index.md
  - Guides:
      - The Bekker–Wong model: model.md
      - Calibrating from data: calibrating.md
      - The virtual test rig: virtual-rig.md
      - Contact angles from images: vision.md
      - Inside a vehicle model: vehicle.md
      - Numerics: numerics.md
  - Validation:
      - Overview: validation/index.md
      - The Bekker–Wong model: validation/model.md
      - Inversion: validation/inversion.md
      - The SPH rig: validation/sph.md
      - The image path: validation/vision.md
      - Vehicle helpers: validation/vehicle.md
  - API reference:
      - diffterra: api/diffterra.md
      - inverse: api/inverse.md
      - diffterra.sph: api/sph.md
      - diffterra.vehicle: api/vehicle.md
      - diffterra.vision: api/vision.md
