#include "io/output.hpp"
