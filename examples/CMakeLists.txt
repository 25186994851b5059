find_package(CLI11 REQUIRED)

add_executable(drtr
  drtr/main.cpp
  drtr/cmd_info.cpp
  drtr/cmd_convert.cpp)
target_link_libraries(drtr PRIVATE drtr::drtr drtr_project_options CLI11::CLI11)
