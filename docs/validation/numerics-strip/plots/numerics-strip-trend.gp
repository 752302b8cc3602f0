set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'numerics-strip-trend.png'
set xlabel 'numerics.cfl'
set ylabel 'front position (m), mean and range of 2 replicas'
set title 'numerics-strip: front_position_m against numerics.cfl'
plot 'numerics-strip-trend.dat' index 0 using 1:2:8:9 with yerrorlines title 'numerics.sound_speed=25', 'numerics-strip-trend.dat' index 1 using 1:2:8:9 with yerrorlines title 'numerics.sound_speed=35', 'numerics-strip-trend.dat' index 2 using 1:2:8:9 with yerrorlines title 'numerics.sound_speed=50'
set output 'numerics-strip-force.png'
set ylabel 'peak force on one baffle or dam (N), mean and range of 2 replicas'
set title 'numerics-strip: peak force on one structure and the Eq. 34 band'
plot 'numerics-strip-trend.dat' index 0 using 1:4:5 with filledcurves fs transparent solid 0.2 title 'Eq. 34 (numerics.sound_speed=25)', 'numerics-strip-trend.dat' index 0 using 1:3:10:11 with yerrorlines title 'peak force (numerics.sound_speed=25)', 'numerics-strip-trend.dat' index 1 using 1:4:5 with filledcurves fs transparent solid 0.2 title 'Eq. 34 (numerics.sound_speed=35)', 'numerics-strip-trend.dat' index 1 using 1:3:10:11 with yerrorlines title 'peak force (numerics.sound_speed=35)', 'numerics-strip-trend.dat' index 2 using 1:4:5 with filledcurves fs transparent solid 0.2 title 'Eq. 34 (numerics.sound_speed=50)', 'numerics-strip-trend.dat' index 2 using 1:3:10:11 with yerrorlines title 'peak force (numerics.sound_speed=50)'
set output 'numerics-strip-volume.png'
set ylabel 'volume past the plane at the end (m3), mean and range of 2 replicas'
set title 'numerics-strip: volume past each flow plane'
plot 'numerics-strip-trend.dat' index 0 using 1:6:12:13 with yerrorlines title 'past p1 (numerics.sound_speed=25)', 'numerics-strip-trend.dat' index 0 using 1:7:14:15 with yerrorlines title 'past p2 (numerics.sound_speed=25)', 'numerics-strip-trend.dat' index 1 using 1:6:12:13 with yerrorlines title 'past p1 (numerics.sound_speed=35)', 'numerics-strip-trend.dat' index 1 using 1:7:14:15 with yerrorlines title 'past p2 (numerics.sound_speed=35)', 'numerics-strip-trend.dat' index 2 using 1:6:12:13 with yerrorlines title 'past p1 (numerics.sound_speed=50)', 'numerics-strip-trend.dat' index 2 using 1:7:14:15 with yerrorlines title 'past p2 (numerics.sound_speed=50)'
