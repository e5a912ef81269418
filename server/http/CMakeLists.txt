# The dashboard (granlab-server serve --http): Boost.Beast from Debian
# (libboost-dev, header-only; TLS by OpenSSL), pages and Chart.js
# (libjs-chart.js) embedded at build time.
find_package(Boost 1.74 REQUIRED)
set(GRANLAB_CHARTJS /usr/share/javascript/chart.js/chart.min.js
    CACHE FILEPATH "Chart.js 3 UMD build (Debian: libjs-chart.js)")
if(NOT EXISTS ${GRANLAB_CHARTJS})
  message(FATAL_ERROR "Chart.js not found at ${GRANLAB_CHARTJS}: apt-get install libjs-chart.js (deploy/setup.sh)")
endif()

set(DASHBOARD_ASSETS
  ${CMAKE_CURRENT_SOURCE_DIR}/assets/dashboard.css
  ${CMAKE_CURRENT_SOURCE_DIR}/assets/common.js
  ${CMAKE_CURRENT_SOURCE_DIR}/assets/sweeps.js
  ${CMAKE_CURRENT_SOURCE_DIR}/assets/sweep.js
  ${CMAKE_CURRENT_SOURCE_DIR}/assets/job.js
  ${CMAKE_CURRENT_SOURCE_DIR}/assets/compare.js
  ${CMAKE_CURRENT_SOURCE_DIR}/assets/server.js
  ${GRANLAB_CHARTJS})
set(ASSETS_CC ${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.cc)
add_custom_command(
  OUTPUT ${ASSETS_CC}
  COMMAND ${CMAKE_COMMAND} "-DOUT=${ASSETS_CC}" "-DFILES=${DASHBOARD_ASSETS}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  DEPENDS ${DASHBOARD_ASSETS} ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  COMMENT "Embedding the dashboard's scripts, style and Chart.js"
  VERBATIM)

add_library(granlab_dashboard STATIC
  api.cc
  context.cc
  csv.cc
  dashboard.cc
  http_server.cc
  message.cc
  pages.cc
  params.cc
  queries.cc
  reports.cc
  router.cc
  ${ASSETS_CC})
target_link_libraries(granlab_dashboard PUBLIC granlab_server_lib Boost::headers OpenSSL::SSL Threads::Threads)
