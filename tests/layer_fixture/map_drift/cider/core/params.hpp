#pragma once
// Listed in the fixture map.
