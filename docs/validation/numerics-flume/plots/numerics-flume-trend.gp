set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'numerics-flume-trend.png'
set xlabel 'numerics.cfl'
set ylabel 'run-out (m), mean and range of 2 replicas'
set title 'numerics-flume: runout_m against numerics.cfl'
plot 'numerics-flume-trend.dat' index 0 using 1:2:8:9 with yerrorlines title 'numerics.sound_speed=25', 'numerics-flume-trend.dat' index 1 using 1:2:8:9 with yerrorlines title 'numerics.sound_speed=35', 'numerics-flume-trend.dat' index 2 using 1:2:8:9 with yerrorlines title 'numerics.sound_speed=50'
set output 'numerics-flume-volume.png'
set ylabel 'volume past the plane at the end (m3), mean and range of 2 replicas'
set title 'numerics-flume: volume past each flow plane'
plot 'numerics-flume-trend.dat' index 0 using 1:6:12:13 with yerrorlines title 'past p1 (numerics.sound_speed=25)', 'numerics-flume-trend.dat' index 0 using 1:7:14:15 with yerrorlines title 'past p2 (numerics.sound_speed=25)', 'numerics-flume-trend.dat' index 1 using 1:6:12:13 with yerrorlines title 'past p1 (numerics.sound_speed=35)', 'numerics-flume-trend.dat' index 1 using 1:7:14:15 with yerrorlines title 'past p2 (numerics.sound_speed=35)', 'numerics-flume-trend.dat' index 2 using 1:6:12:13 with yerrorlines title 'past p1 (numerics.sound_speed=50)', 'numerics-flume-trend.dat' index 2 using 1:7:14:15 with yerrorlines title 'past p2 (numerics.sound_speed=50)'
