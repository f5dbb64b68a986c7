# Third-party dependencies of the optional components, shared by the build tree and the
# installed package (elementalConfig.cmake includes this file).
find_package(PkgConfig REQUIRED)
# Bullet's double-precision build by default (its .pc sets BT_USE_DOUBLE_PRECISION, which must match
# the library); ELEMENTAL_BULLET_DOUBLE=OFF links Debian's single-precision build instead (an option
# of ours with its own measured row: README, "Performance", solver settings).
if(NOT DEFINED ELEMENTAL_BULLET_DOUBLE)
  set(ELEMENTAL_BULLET_DOUBLE ON)
endif()
if(NOT TARGET PkgConfig::elemental_bullet)
  if(ELEMENTAL_BULLET_DOUBLE)
    pkg_check_modules(elemental_bullet REQUIRED IMPORTED_TARGET GLOBAL bullet-float64)
  else()
    pkg_check_modules(elemental_bullet REQUIRED IMPORTED_TARGET GLOBAL bullet)
    # What the headers check the library against (sim/bullet_world.hpp).
    set_property(TARGET PkgConfig::elemental_bullet APPEND PROPERTY INTERFACE_COMPILE_DEFINITIONS ELEMENTAL_BULLET_SINGLE)
  endif()
endif()
if(NOT TARGET PkgConfig::elemental_osmesa)
  pkg_check_modules(elemental_osmesa REQUIRED IMPORTED_TARGET GLOBAL osmesa)
endif()
if(NOT TARGET CURL::libcurl)
  find_package(CURL REQUIRED)
endif()
