# granlab CLI. The pure logic (range parsing, sweep building, table
# formatting, progress bars, exit codes, config resolution) and the RPC
# commands live in granlab_client_lib so they can be unit tested;
# main.cc only declares the command line (CLI11 is slow to compile: keep it
# in main.cc alone).
add_library(granlab_client_lib STATIC
  args.cc
  commands.cc
  config.cc
  export_files.cc
  export_lammps.cc
  export_snapshots.cc
  export_vtk.cc
  gnuplot.cc
  plot_job.cc
  plot_kinds.cc
  plot_packing.cc
  plot_fetch.cc
  plot_rows.cc
  plot_sweep.cc
  pareto.cc
  progress.cc
  rpc_client.cc
  status_map.cc
  study.cc
  study_grid.cc
  study_metrics.cc
  study_projection.cc
  study_report.cc
  study_run.cc
  study_server.cc
  sweep_input.cc
  table_format.cc
  watch.cc)
target_include_directories(granlab_client_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(granlab_client_lib
  PUBLIC granlab_proto granlab_rpc granlab_dem nlohmann_json::nlohmann_json)

add_executable(granlab main.cc)
target_link_libraries(granlab PRIVATE granlab_client_lib CLI11::CLI11)
