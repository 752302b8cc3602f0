set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'check-dam-spacing-trend.png'
set xlabel 'rules.check_dam_spacing.n (m)'
set ylabel 'run-out (m), mean and range of 2 replicas'
set title 'check-dam-spacing: runout_m against rules.check_dam_spacing.n'
plot 'check-dam-spacing-trend.dat' index 0 using 1:2:8:9 with yerrorlines title 'cases'
set output 'check-dam-spacing-force.png'
set ylabel 'peak force on one baffle or dam (N), mean and range of 2 replicas'
set title 'check-dam-spacing: peak force on one structure and the Eq. 34 band'
plot 'check-dam-spacing-trend.dat' index 0 using 1:4:5 with filledcurves fs transparent solid 0.2 title 'Eq. 34 (cases)', 'check-dam-spacing-trend.dat' index 0 using 1:3:10:11 with yerrorlines title 'peak force (cases)'
set output 'check-dam-spacing-volume.png'
set ylabel 'volume past the plane at the end (m3), mean and range of 2 replicas'
set title 'check-dam-spacing: volume past each flow plane'
plot 'check-dam-spacing-trend.dat' index 0 using 1:6:12:13 with yerrorlines title 'past p1 (cases)', 'check-dam-spacing-trend.dat' index 0 using 1:7:14:15 with yerrorlines title 'past p2 (cases)'
