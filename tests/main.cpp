// The one doctest main of the suite (doctest's own example layout), and the one definition of
// stb_image's decoder, which the picture tests use to read back the PNGs our commands write.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>
#define STB_IMAGE_IMPLEMENTATION
#include <stb/stb_image.h>
