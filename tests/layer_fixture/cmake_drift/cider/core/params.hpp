#pragma once
// A clean header: what check_layers.py must refuse here is cmake_drift/CMakeLists.txt.
