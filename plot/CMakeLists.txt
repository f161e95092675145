#rapid_plot : self - contained HTML pages and inline SVG charts, as plain text(no Qt, no I / O):
#what `rapid report` draws with and the page shell `rapid sim-- animate` writes.
rapid_library(rapid_plot SOURCES html.cpp svg.cpp HEADERS html.h svg.h)
