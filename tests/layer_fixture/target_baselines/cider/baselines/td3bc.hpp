#pragma once
// A stand-in for the real header: the fixture needs the file to exist.
