# Third-party dependencies of the optional components, shared by the build tree and the
# installed package (elementalConfig.cmake includes this file).
find_package(PkgConfig REQUIRED)
if(NOT TARGET PkgConfig::elemental_bullet)
  # The double-precision Bullet: its .pc sets BT_USE_DOUBLE_PRECISION, which must match the library.
  pkg_check_modules(elemental_bullet REQUIRED IMPORTED_TARGET GLOBAL bullet-float64)
endif()
if(NOT TARGET PkgConfig::elemental_osmesa)
  pkg_check_modules(elemental_osmesa REQUIRED IMPORTED_TARGET GLOBAL osmesa)
endif()
if(NOT TARGET CURL::libcurl)
  find_package(CURL REQUIRED)
endif()
