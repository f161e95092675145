// What loading Qt costs a program's start (docs/benchmarks.md, "Issue 15, sixteenth session"):
// built twice, without and with -DWITH_APP, and timed against /bin/true and `rapid --version`.
// A stand-alone program, not built by CMake:
//   QT="$(pkg-config --cflags --libs Qt6Core)"
//   g++ -O2 -fPIC tests/bench/qt_start.cpp -o /tmp/qt_link $QT
//   g++ -O2 -fPIC -DWITH_APP tests/bench/qt_start.cpp -o /tmp/qt_app $QT
//   perf stat -r 30 /tmp/qt_link; perf stat -r 30 /tmp/qt_app
#ifdef WITH_APP
#include <QCoreApplication>
int main(int argc, char** argv) {
  QCoreApplication app(argc, argv);  // what every rapid command constructs first
  return 0;
}
#else
#include <QString>
int main(int argc, char**) {
  // One call into Qt6Core, so that the library is linked and loaded.
  return QString::number(argc).size() > 5 ? 1 : 0;
}
#endif
