// A shared library without the tbp entry points: loading it must fail with a message
// naming the library and the missing symbol.
extern "C" int some_unrelated_function() { return 42; }
