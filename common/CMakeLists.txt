# Errors, NPY files, atomic output files, small utilities every module may use.
m2d_module(common DEPS nlohmann_json::nlohmann_json)
