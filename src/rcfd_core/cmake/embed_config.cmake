# Writes a header holding the built-in robots' specs (config/robots/*.yaml) and their MJCF models
# (config/mjcf/*.xml) as raw string literals, keyed by their path under config/ (cmake -P script:
# -DCONFIG_DIR=... -DOUT=...).
set(content "// generated from config/robots and config/mjcf by embed_config.cmake; do not edit\n#pragma once\n")
string(APPEND content "struct EmbeddedConfigFile {\n  const char* path;\n  const char* text;\n};\n")
string(APPEND content "static const EmbeddedConfigFile kEmbeddedConfig[] = {\n")
foreach(robot hopper walker2d halfcheetah)
  foreach(file robots/${robot}.yaml mjcf/${robot}.xml)
    file(READ ${CONFIG_DIR}/${file} text)
    string(APPEND content "    {\"${file}\", R\"RCFDCONFIG(${text})RCFDCONFIG\"},\n")
  endforeach()
endforeach()
string(APPEND content "};\n")
file(WRITE ${OUT}.tmp "${content}")
file(RENAME ${OUT}.tmp ${OUT})
