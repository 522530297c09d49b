name: mechatlas
display_name: mechatlas
contributions:
  commands:
    - id: mechatlas.tension_surface
      python_name: mechatlas.napari:tension_surface
      title: Mesh labels and colour by surface tension
    - id: mechatlas.get_reader
      python_name: mechatlas.napari:get_reader
      title: Read a mechatlas atlas
  readers:
    - command: mechatlas.get_reader
      filename_patterns: ["*.vtp", "*.vtk", "*.ply"]
      accepts_directories: false
  widgets:
    - command: mechatlas.tension_surface
      display_name: Surface tensions
      autogenerate: true
