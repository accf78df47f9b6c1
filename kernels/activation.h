// The activations a kernel's epilogue can apply. Shared by every kernel family.
#pragma once

namespace m2d {

enum class Activation : int { none = 0, relu = 1, sigmoid = 2 };

}  // namespace m2d
