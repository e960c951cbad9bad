#pragma once
// Not listed in the fixture map.
