# m2d-server over loopback (docs/server.md): the documented clients, refusals, slow clients,
# shutdown, metrics and tokens. Each entry starts its own servers on free ports.
if(TARGET m2d-server)
  set(m2d_server_tests
      "server_clients\;test_clients.py\;curl\;python"
      "server_clients_fetch\;test_clients.py\;js"
      "server_refusals\;test_clients.py\;refusals"
      "server_slow_clients\;test_slow_clients.py"
      "server_drain\;test_drain.py"
      "server_metrics_auth\;test_metrics_auth.py")
  foreach(entry IN LISTS m2d_server_tests)
    list(POP_FRONT entry name script)
    add_test(NAME ${name}
             COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/${script} ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}
                     ${PROJECT_SOURCE_DIR} ${entry})
    # 77: node is missing for the fetch client (install-deps.sh installs it).
    set_tests_properties(${name} PROPERTIES LABELS fast TIMEOUT 120 SKIP_RETURN_CODE 77)
  endforeach()
endif()
