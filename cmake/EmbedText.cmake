# Run with -DIN=file -DOUT=file.cpp -DSYMBOL=name: writes a C++ file holding IN's text.
file(READ ${IN} content HEX)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "'\\\\x\\1'," bytes "${content}")
file(WRITE ${OUT} "// Generated from ${IN}; do not edit.\n#include <string_view>\n"
  "namespace { const char k${SYMBOL}Data[] = {${bytes} 0}; }\n"
  "extern const std::string_view ${SYMBOL};\n"
  "const std::string_view ${SYMBOL}(k${SYMBOL}Data, sizeof(k${SYMBOL}Data) - 1);\n")
